"""Rooms: floor plans, openings, furniture from the catalogues, decor and clutter, materials, lights; and the user's Replica scans."""
