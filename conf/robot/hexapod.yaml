# hexapod: six 3-joint legs, 18 actuated joints, observation 66
defaults: [robot_schema, _self_]
name: hexapod
