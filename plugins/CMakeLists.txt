# Strategy plugins (issue 3). The law interface lives in interface/ and is added from the top.
