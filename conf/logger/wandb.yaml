# dashboard backend: wandb (offline automatically when no W&B credentials are set)
defaults: [logger_schema, _self_]
backend: wandb
