"""Live browser viewer (viser): a policy running in one world with contact controls
(``cm-play --viewer``), and a kinematic clip player (``tools/show_clip.py --viewer``)."""
