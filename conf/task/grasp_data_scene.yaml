defaults:
  - /schema/task@_here_: grasp_data_scene
  - _self_
