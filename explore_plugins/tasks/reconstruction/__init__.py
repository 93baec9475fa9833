"""reconstruction: concepts, transformer, trainer, task and the paradigm reward."""
