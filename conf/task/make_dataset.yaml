defaults:
  - /schema/task@_here_: make_dataset
  - _self_
