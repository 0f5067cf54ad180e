# the continual curriculum of the paper: each cycle walks, wiggles, then bobs
defaults: [curriculum_schema, _self_]
name: walk_wiggle_bob
behaviors: [walk, wiggle, bob]
