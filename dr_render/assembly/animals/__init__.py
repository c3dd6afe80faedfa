"""Animals: artist models from 0 A.D. moving with their own clips, and procedural bodies for the categories no package covers."""
