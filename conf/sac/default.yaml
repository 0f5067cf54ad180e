# SAC of the paper's Table S8 (quadruped / hexapod)
defaults: [sac_schema, _self_]
gamma: 0.99
actor_lr: 3.0e-4
critic_lr: 3.0e-4
alpha_lr: 3.0e-3
alpha_init: 0.2
target_entropy: null
target_tau: 0.003
grad_clip: 1.0
# actor (the paper) or actor_critic (what the authors' code carried between phases)
carry: actor
# torch.compile the SAC loss and its backward (once per process; what it costs and gains: docs/performance_notes.md)
compile: false
# inductor (fused C++ kernels, fastest on CPU; needs a C++ compiler), aot_eager (PyTorch's own kernels, no
# TorchRL Python overhead), or auto: inductor where g++ or $CXX exists, else aot_eager
compile_backend: auto
# the two Q-nets through torch.vmap (true) or one after the other (false, faster eager on CPU);
# null: vmap exactly when compiled (the sequential path cannot be compiled without retracing)
vmap_qnets: null
