"""Pictures of runs: off-screen MuJoCo rendering of trajectories, figures, MP4 writing.

- :mod:`.render`: videos and stills of a saved or fresh collision, members coloured by utilisation;
- :mod:`.plots`: saving figures and the stress report's plot;
- :mod:`.video`: the one MP4 writer (mediapy with imageio-ffmpeg's ffmpeg).
"""
