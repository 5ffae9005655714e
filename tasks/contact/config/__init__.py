"""The ContactMimic recipe per robot: one folder per robot (``g1/``), each with the env
configs its tasks build. The registry does not import it when it lists the tasks (the
family's ``HELPERS``)."""
