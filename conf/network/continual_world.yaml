# the Continual World actor: 4 x 256, LayerNorm -> tanh first, then leaky ReLU
defaults: [network_schema, _self_]
depth: 4
width: 256
activation: leaky_relu
layernorm_tanh_first: true
