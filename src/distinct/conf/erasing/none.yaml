# @package _global_
# no erasing: the default, except for data=meshes (erasing=none turns it off there)
erasing: null
