"""Reading and writing sequences: the layout, what is stored and how precisely, EXR, atomic
files, the sequence reader and finding sequences, video files, and the reading of user files.
The one layer of dr_render that readers, validate, export and dynamic_stereo use for files."""
