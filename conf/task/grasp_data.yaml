defaults:
  - /schema/task@_here_: grasp_data
  - _self_
