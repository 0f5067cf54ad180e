# Meta-World v3 faucet-close-v3 (robot=sawyer): turn the faucet handle closed
# (Meta-World's own reward, 0..10 per step, and success flag)
defaults: [behavior_schema, _self_]
name: faucet_close
metaworld_task: faucet-close-v3
