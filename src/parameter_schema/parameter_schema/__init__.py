"""The one schema of a rig parameter (pure Python, no ROS, no numpy).

``spec``: ``ParamSpec`` (name, default and its type, unit, range, choices, description) and
``spec_field`` / ``field_specs``, which declare a dataclass field's ``ParamSpec`` beside the field
(road profiles, gains). Node parameter tables, road-profile parameters and the laws' gains all use
it, so each parameter is declared once, in one shape.
"""
