setup: orthographic
