# the Continual World agent (continualworld/sac/models.py): Linear(256) -> LayerNorm -> tanh, then 3 x Linear(256)
# with leaky ReLU; separate loc and log-std heads; critics with the same trunk; Keras/TensorFlow defaults
defaults: [network_schema, _self_]
depth: 4
width: 256
activation: leaky_relu
layernorm_tanh_first: true
# tf.nn.leaky_relu's default slope (PyTorch's is 0.01)
leaky_relu_slope: 0.2
# Keras' LayerNormalization epsilon (PyTorch's is 1e-5)
layernorm_eps: 1.0e-3
head: log_std
init: glorot
critic_like_actor: true
