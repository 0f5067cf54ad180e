# Meta-World v3 handle-press-side-v3 (robot=sawyer): press the handle down from the side
# (Meta-World's own reward, 0..10 per step, and success flag)
defaults: [behavior_schema, _self_]
name: handle_press_side
metaworld_task: handle-press-side-v3
