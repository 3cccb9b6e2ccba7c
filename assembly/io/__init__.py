"""Files: atomic writes, folder locks, glTF, report and pose files, read-back of folders."""
