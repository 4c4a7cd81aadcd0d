"""The application wing: the command line, reports, plots, meshes, the HTML and live
views (docs/architecture.md)."""
