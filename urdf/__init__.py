"""URDF files shipped with taskspace (installed as the package ``taskspace.urdf``)."""
