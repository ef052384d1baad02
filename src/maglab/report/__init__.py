"""The main job's outputs: the reproduction table of the sources and the HTML/JSON/Markdown report."""
