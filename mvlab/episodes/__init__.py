"""Episode loops that drive the simulator, one module per protocol (paper V-A, V-D).

Above ``sim``, ``grasp``, ``learn`` and ``record``; below ``run``: the task modules in
``mvlab.run.tasks`` only wire settings and the recorder into these loops.
"""
