"""Bring-up and tools of the active-suspension rig: offline simulator, studies, bags, CLI."""
