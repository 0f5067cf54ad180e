# Meta-World v3 stick-pull-v3 (robot=sawyer): grasp the stick and pull the thermos to the goal with it
# (Meta-World's own reward, 0..10 per step, and success flag)
defaults: [behavior_schema, _self_]
name: stick_pull
metaworld_task: stick-pull-v3
