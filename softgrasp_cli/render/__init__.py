"""Pictures of a grasp's contact: what ``softgrasp render`` draws and ``score --patches`` writes.

``contact`` gathers a candidate's patches (no plotting library); ``picture`` draws them and
``plots`` draws a sweep's curves with matplotlib (this folder is the only one that imports
it); ``scene`` builds a trimesh scene (glTF, PLY).
"""
