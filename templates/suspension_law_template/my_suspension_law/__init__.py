"""A control law for the active-suspension rig (the template of docs/writing_a_controller.md)."""
