# (filled by the io module)
