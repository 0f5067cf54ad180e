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
# torch.compile the SAC loss (faster updates after ~30 s of compilation per phase)
compile: false
