defaults:
  - /schema/task@_here_: scene_capture
  - _self_
