# single-behaviour control: the same number of phases per cycle as the continual curriculum
defaults: [curriculum_schema, _self_]
name: bob_only
behaviors: [bob, bob, bob]
