"""IROS-Nav common package: messages, codec, keys, config, runtime."""
