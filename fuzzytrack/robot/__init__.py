"""The robot: serial protocol and link, the tracking loop, the controller registry, the virtual robot."""

__all__: list[str] = []
