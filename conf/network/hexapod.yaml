# the paper's hexapod networks: 2 x 250 ReLU
defaults: [network_schema, _self_]
depth: 2
width: 250
activation: relu
