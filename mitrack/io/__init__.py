"""Input and output: strict TOML tables (errors name the file and the field), the one set of
checks on numbers read from files (:mod:`~mitrack.io.validate`), atomic writes, images
checked whole and RGB (:mod:`~mitrack.io.images`), CSV tables, and the colour transfer
curves used on both sides of the score. Imports only numpy and the standard library."""
