# Meta-World v3 peg-unplug-side-v3 (robot=sawyer): pull the peg sideways out of its hole
# (Meta-World's own reward, 0..10 per step, and success flag)
defaults: [behavior_schema, _self_]
name: peg_unplug_side
metaworld_task: peg-unplug-side-v3
