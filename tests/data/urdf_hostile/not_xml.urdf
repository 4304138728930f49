this is not a robot description, just words
second line
