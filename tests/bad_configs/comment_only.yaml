# only a comment: still empty

