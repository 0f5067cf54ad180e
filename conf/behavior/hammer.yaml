# Meta-World v3 hammer-v3 (robot=sawyer): hammer the nail into the wall
# (Meta-World's own reward, 0..10 per step, and success flag)
defaults: [behavior_schema, _self_]
name: hammer
metaworld_task: hammer-v3
