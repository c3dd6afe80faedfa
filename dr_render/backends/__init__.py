"""Renderer backends. Only ``blender`` exists; it is the one place that imports bpy."""
