# Turntable renders of the procedural 51-category library (mvlab.sim.library)
name: synthetic
categories: 51
instances_per_category: 6
views_per_instance: 36
