defaults:
  - /schema/task@_here_: train_grasp
  - _self_
