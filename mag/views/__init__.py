"""Views: the paper's figures and grasp maps (matplotlib), the 3D viewer (viser), the paper report,
object surfaces and the overlap of grasp regions.

May import: the entry points (mag.evaluate, mag.coop), mag.results and everything below them.
Heavy libraries (matplotlib, viser) load only in the modules that need them.
"""
