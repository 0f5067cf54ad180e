# Ant-like quadruped: 8 actuated joints, observation 36
defaults: [robot_schema, _self_]
name: quadruped
