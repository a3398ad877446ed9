"""Built-in data of tensegrity-mj: vehicle specs (*.toml), the material catalog and the MJCF
generated from the specs (*.xml). Installed as the package data ``tensegrity_mj.models``
(pyproject.toml maps this folder there); read it through ``tensegrity_mj.resources``."""
