"""tensegrity-mj: a MuJoCo sandbox for collision-resilient tensegrity aerial vehicles."""
__version__ = "0.1.0"
