defaults:
  - /schema/task@_here_: grasp_eval
  - _self_
