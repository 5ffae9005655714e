"""The contact-conditioned family (the ContactMimic recipe, ``recipe.py``): one module per
motion registering its three ids, and Contact-Clip (any labelled clip, its command in
``clip_command.py``)."""
