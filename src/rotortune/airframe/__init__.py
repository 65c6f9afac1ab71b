"""The airframe: the validated vehicle file and what its geometry and units can do."""
