"""People: MakeHuman bodies, clothes, captured motion and its retargeting, walking styles and acts; and the user's own characters and motion."""
