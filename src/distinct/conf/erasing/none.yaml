# @package _global_
# no erasing (the default; `erasing=null` on the command line means the same)
erasing: null
