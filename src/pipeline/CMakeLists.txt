# (filled by the pipeline module)
