"""Robot hands of any embodiment: loading (URDF, MJCF, Menagerie, built-in), morphology, mirroring.

Entry point: `unibyd.hands.load.load_hand`.
"""
