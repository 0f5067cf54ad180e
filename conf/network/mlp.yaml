# the paper's quadruped actor and critic: 2 x 150 ReLU
defaults: [network_schema, _self_]
depth: 2
width: 150
activation: relu
layernorm_tanh_first: false
