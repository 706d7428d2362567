"""Input and output: strict TOML tables (errors name the file and the field), atomic writes,
images and CSV tables, and the colour transfer curves used on both sides of the score.
Imports only numpy and the standard library."""
