# (filled by the app module)
