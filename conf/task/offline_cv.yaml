defaults:
  - /schema/task@_here_: offline_cv
  - _self_
