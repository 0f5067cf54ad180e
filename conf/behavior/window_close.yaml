# Meta-World v3 window-close-v3 (robot=sawyer): slide the window closed
# (Meta-World's own reward, 0..10 per step, and success flag)
defaults: [behavior_schema, _self_]
name: window_close
metaworld_task: window-close-v3
