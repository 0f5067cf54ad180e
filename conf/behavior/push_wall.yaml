# Meta-World v3 push-wall-v3 (robot=sawyer): push the puck around a wall to the goal
# (Meta-World's own reward, 0..10 per step, and success flag)
defaults: [behavior_schema, _self_]
name: push_wall
metaworld_task: push-wall-v3
